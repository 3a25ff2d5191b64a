# Landing sequences you bring (images + poses.csv + calibration.json + manifest, the same layout as
# the synthetic ones): data.root=<folder of approach folders>; give data.runway when the manifests
# carry none.
defaults:
  - landing_synth

root: ???
synthesize_if_missing: false
