"""Detection data: YOLO and COCO readers/writers, the Halmstad converter, augmentation, the DataModule."""
