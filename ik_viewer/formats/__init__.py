"""Files: the ASF, AMC and BVH readers and writers, the text and atomic-file helpers,
and loading any of them by extension (:mod:`~ik_viewer.formats.inputs`)."""
