"""SegMap segments in the runtime: segmappy I/O, voxel preprocessing, eigenvalue descriptors."""
