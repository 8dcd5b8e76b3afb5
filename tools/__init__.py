"""Development tools of heli-mj, run from a clone (not part of the installed package): the result tables
(`python -m tools.report`) and the browser check of Rerun recordings (`python -m tools.check_recording`,
`make check-recording`)."""
