"""The tactile-guided tracking environment: rewards, terminations, augmentation, references, obs groups."""
