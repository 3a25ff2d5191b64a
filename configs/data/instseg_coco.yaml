# Any COCO instances file (polygons or RLE): data.annotations=<file.json> [data.image_root=<dir>]
# [data.val_annotations=... data.test_annotations=...]; without separate files it is split by image
# (or by the images' "sequence" field). Default: the real labelme sample beside the checkout.
_target_: datasets.instseg.datamodule.InstanceSegDataModule
annotations: ${paths.shared_data_dir}/coco_labelme/annotations.json
image_root: null
val_annotations: null
test_annotations: null
synthesize_if_missing: false
synth: null
flip_prob: 0.5
split_fractions: [0.34, 0.33, 0.33]
split_seed: 0
split: test
batch_size: 2
eval_batch_size: 2
num_workers: 0
pin_memory: false
persistent_workers: false
seed: ${seed}
