"""Instance segmentation data: COCO reader (polygons + RLE), pycocotools evaluation, DataModule."""
