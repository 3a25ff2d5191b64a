"""Geo-localization sequences (PiLoT/UAVD4L-compatible): pose convention, manifest, writer, reader, training samples."""
