"""The ground: the paper's Gaussian hills (Eq. 1), heightmaps, GeoTIFF DEMs with their posts and
the georeference (``terrain``, ``posts``, ``geo``, compiled kernels ``_bicubic``, ``_hills``).
"""
