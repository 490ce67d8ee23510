"""``canrig drive``: talk to one drive, virtual or real, over any python-can bus (canopen's master)."""
