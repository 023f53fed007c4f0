"""The Distracting Control Suite: dm_control tasks under background, camera and color distractions."""
