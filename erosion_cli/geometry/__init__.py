"""The sets a plan must avoid or stay in (spheres, boxes, polytopes, pair separations, the workspace), fixed or moving, and the distances and outlines between them."""
