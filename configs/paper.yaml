# The paper's training setup: XBGdv2_2 RGB-D network, 224 px,
# frozen COCO YOLOv8n backbone, Adam lr 3e-4, batch 64, 20 epochs, MSE on z-scored targets.
# Weights: convert once with `xbg weights import yolov8n.pt weights/yolov8n_backbone.safetensors`.
# Difference from the reference, on purpose: backbone BatchNorm stays in eval mode (bn: train
# reproduces the reference's drifting statistics) and a validation split by episode is kept.
dataset: ""            # --dataset DIR
out: runs/paper
model:
  preset: paper
  variant: rgbd        # rgbd | rgb | depth (the paper's ablations)
  backbone:
    weights: weights/yolov8n_backbone.safetensors
    trainable: false
    bn: eval
augment:
  enabled: true        # the reference's nine RGB transforms, p = 0.3 per frame
  p: 0.3
  per: frame
epochs: 20
batch_size: 64
lr: 0.0003
val_fraction: 0.2
seed: 0
precision: auto        # bf16 autocast where the device supports it
channels_last: true
feature_cache: auto    # only active with augmentation off (backbone features then fixed)
