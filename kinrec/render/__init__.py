"""Kinect-like renders of meshes and synthetic table scenes with exact ground truth (``kinrec render``)."""
