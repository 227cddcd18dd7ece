"""The model side of the diagnosis: the parameters it varies (candidates), DEM runs (runs), the analytic stand-in (stand_in), synthetic twins (twin), run designs (designs) and the emulator."""
