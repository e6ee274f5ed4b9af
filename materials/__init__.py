"""Built-in polyfem material plugins (installed as ``polyfem_materials``).

They register through the entry-point group ``polyfem.materials`` exactly as a
third-party plugin would; they import nothing from polyfem but
:mod:`polyfem.material` (and its ``errors``).
"""
