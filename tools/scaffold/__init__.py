"""Scaffolds: ``canrig new law`` (:mod:`canrig.tools.scaffold.law`, its files in
:mod:`canrig.tools.scaffold.templates`)."""
