"""Making policies: demonstration datasets, frame rendering, the train loop."""
