# CPU quick start and the demo's network (`xbg demo` trains exactly this; its walking network
# adds `--walk-weight 4`). NOT the paper's network: 96 px images, width 128, narrower depth CNN
# (unshuffle stem: 2x2 depth pixels folded into channels, 1.6x faster training step),
# fusion kernel 3 (= the 3x3 map size at 96 px). Backbone randomly initialised (and
# BN-calibrated on training frames) unless `--backbone-weights` names a file from
# `xbg weights import`. Augmentation off so the frozen-backbone feature cache is used and
# the distinct frames of each batch of grouped windows are encoded once.
dataset: ""
out: runs/small
model:
  preset: small
  variant: rgbd
  behaviour_classes: 7  # for behaviour_weight: a head naming the behaviour (training only)
  chunk_steps: 10  # action chunk: the states 0.1 ... 1 s ahead; the runner sends the mean of those due
  backbone:
    weights: null
augment:
  enabled: false
epochs: 5
batch_size: 64
group_windows: 8  # runs of 8 neighbouring windows per batch: 184 distinct frames encoded per 64 windows
lr: 0.001
val_fraction: 0.2
precision: auto
feature_cache: auto
keyframe_weight: 1.0  # windows the state's own extrapolation misses weigh more (copycat)
state_noise: 0.2  # Gaussian noise on the z-scored state input: fewer false triggers, same mean success
behaviour_weight: 0.1  # auxiliary loss: each frame's image features name the behaviour
