"""Maps of the tools a user could pick instead: ZoomOut, rigid ICP, BIM's stored results."""
