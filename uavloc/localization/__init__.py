"""Geo-localization at run time: the numpy JNGO optimiser and (later) the PiLoT tracking pipeline."""
