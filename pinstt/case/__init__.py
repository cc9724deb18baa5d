"""Case settings: the validated settings file, its derived defaults, and derived variants."""
