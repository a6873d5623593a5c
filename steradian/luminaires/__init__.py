"""Luminaires and lighting: the one home of what lighting practice reads, measures and draws.

- :mod:`~steradian.luminaires.files`: IES LM-63 and EULUMDAT photometric files, read (checked,
  bounded) and written from a C-gamma intensity table;
- :mod:`~steradian.luminaires.grid`: illuminance on a calculation plane (``measure irradiance
  --grid``) and its lighting statistics (Emin, Eavg, Emax, U0);
- :mod:`~steradian.luminaires.charts`: false-colour maps with isolux lines, polar candela diagrams;
- :mod:`~steradian.luminaires.falsecolor`: which figure a false-colour picture of an EXR layer shows.

Core modules: they import only the core (the ``photometric`` plugin reads its files through
:mod:`~steradian.luminaires.files`); the intensity map they tabulate is
:func:`steradian.farfield.intensity_map`, a measurement beside the probes and flux.
The modules are imported by name (this package imports none of them: the plugin's file reader
does not pull in the grid's renderer or matplotlib).
"""

__all__: list[str] = []
