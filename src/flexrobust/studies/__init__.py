"""The documents' studies as runnable, parameterised workflows: each module
``flexrobust.studies.<name>`` has ``run(**overrides) -> StudyResult`` and a command line
``python -m flexrobust.studies.<name> [--json] [--out DIR] [--<override> VALUE ...]``.

* ``direct_drive_mu``: 001, robust performance of the direct-drive RRR arm (closed-loop
  identification over 16 postures, W_delta, mu-synthesis per joint, tracking vs PD).
* ``flexible_link_gpi``: 003, adaptive two-stage GPI control of a flexible link with unknown
  payload (algebraic natural-frequency estimation, certainty-equivalence switching).
* ``passivity_ecp``: 002, passivity-based control of the ECP torsional apparatus (mu-tip rate,
  mu*, stability boundaries, PD / feedforward / adaptive tracking).
"""
