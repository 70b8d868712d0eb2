"""A live browser view of a run, and MCAP recordings of it (``python -m antnav.viewer``)."""
