"""Mechanisms as data: planar parallel mechanisms declared in files and their generic solver."""
