"""Camera geometry and units, the bottom layer under every service.

Pure numpy over plain data: pinhole intrinsics with back-projection and projection
(`camera`), depth units (`units`), the vertical and the floor from an empty-scene depth
frame (`vertical`, `floor`) and the Table I measures of the seven-ellipsoid model with their
error model (`measures`, `uncertainty`). It imports nothing of `services` but itself and may
import `schemas`, so that sensor, perception and nisa share one definition of each without
importing one another.

Frames: the OpenCV camera frame (x right, y down, z forward), metres; pixel (u, v) = (column,
row) with integer coordinates at pixel centres.
"""
