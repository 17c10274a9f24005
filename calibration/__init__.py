"""calibration — spheres, highlights, lights, alignment and intensity correction.

Pure maths on arrays (except ``report``, which writes the overlay PNGs). Imports
``rtiacq.core`` only.
"""
