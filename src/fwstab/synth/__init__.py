"""Synthetic FWStab-like data with exact ground truth (SPEC 4): flight, IMU, scene, foreground, clip generation."""
