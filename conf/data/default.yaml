root: episodes  # folder of episodes; each one's metadata names its split (train or test)
window_length: 8  # paper: training sequences of 8 contiguous samples
window_stride: 8  # paper: non-overlapping sequences
val_fraction: 0.15  # of the training frames, held out by episode
normal_per_anomalous: 1.0  # normal windows per anomalous sample (reference: about 1)
flip_anomalous: true  # failure flip augmentation (reference)
colour_jitter_p: 0.5  # reference; online path only (no jitter with the feature cache)
feature_cache: true  # cache the frozen trunk's outputs beside the episodes
batch_size: 16  # windows per batch
eval_chunk_length: 64  # frames per evaluation chunk (state carried across chunks)
num_workers: 0
preprocess:
  lidar_clip_m: 1.85  # reference
  focal_px: 460.0  # reference path projection
  camera_height_m: 0.23
  path_line_px: 6
  path_roi_top: 112
  path_poses: 10
