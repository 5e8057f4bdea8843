"""MJCF models shipped with mccb's simulator (installed as the package ``sim.assets``)."""
