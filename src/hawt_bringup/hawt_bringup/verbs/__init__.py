"""The ``hawt`` verbs whose code is in hawt_bringup: one module per verb, each with a
``register(sub)``; :data:`hawt_bringup.cli.VERBS` lists every verb and its module."""
