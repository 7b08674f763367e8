"""CT import: from a scan to an airway surface (no simulation).

- volume: reading NRRD, NIfTI and DICOM series with their geometry (SimpleITK), LPS to RAS;
- threshold: the air/tissue threshold from the scan's histogram;
- airway: the air component that is the airway (automatic, by a seed, or from a label map);
- surface: marching cubes, Taubin smoothing, decimation;
- anatomy_folder: the anatomy folder `import-ct` writes (tissue.stl, tissue_cropped.stl, anatomy.toml).

Imports `anatomy`, `files` and the foundation modules.
"""
