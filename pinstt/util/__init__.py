"""Small helpers every floor may use: progress, did-you-mean, optional extras, held imports."""
