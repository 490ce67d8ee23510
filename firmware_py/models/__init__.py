"""The controller's own models of its plants (it never imports the rig's)."""
