"""Real captures in: light files, photographs, radiometry, camera, resampling onto a light grid."""
