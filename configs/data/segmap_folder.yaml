# Any segment database in the segmappy layout (e.g. segmappy's public KITTI sets): data.root=<folder>.
defaults:
  - segmap_synth

root: ???
synthesize_if_missing: false
