"""Training of the XBG network: one linear loop, augmentation, feature cache, resumable state."""
