"""One module per stage: its command line (SPEC) and its work, run(inputs, out, params, ctx).

The standalone scripts in stages/ are a few lines around these; nssm.catalog lists them.
"""
