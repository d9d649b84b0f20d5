"""Input and output at the edges (CONTRACT.md): TUM sequences (``sequence``, ``tum_lists``,
``camera_file``), trajectories, label PNGs (``labels``), PLY, the wall JSON of the model
(``psm_json``), interpretation.json (``interpretation``) and the output folder of a run
(``recorder``). Modules here import the typed values and the model, never the stages."""
