"""Face and motion design by IEC + non-IEC fusion (thesis chapter 5).

A person evolves a 10-gene design (face p1..p6, body motion p7..p10) with paired-comparison
differential evolution; where they do not choose, a case base of designs they scored chooses
for them. Finished designs are stored by name (an emotion) for the daemon to show and play.

    from babi.design import DesignStore
    design = DesignStore().load("pleasure")
    svg, motion = design.face_svg(), design.motion()
"""

from babi.design.cases import Case, CaseBase, estimate_score, max_distance
from babi.design.de import Bounds, DEConfig, MinimizeResult, make_children, minimize
from babi.design.face import FaceParams, face_svg, talking_frames, talking_svg
from babi.design.genes import GENE_BOUNDS, GENES, Genes, motion_from_genes
from babi.design.session import Candidate, DesignSession, PairDecision, SessionLog, Slot
from babi.design.store import EMOTIONS, Design, DesignStore
from babi.design.wireframe import body_model, pose_frames, project, wireframe_svg

__all__ = [
    "EMOTIONS",
    "GENES",
    "GENE_BOUNDS",
    "Bounds",
    "Candidate",
    "Case",
    "CaseBase",
    "DEConfig",
    "Design",
    "DesignSession",
    "DesignStore",
    "FaceParams",
    "Genes",
    "MinimizeResult",
    "PairDecision",
    "SessionLog",
    "Slot",
    "body_model",
    "estimate_score",
    "face_svg",
    "make_children",
    "max_distance",
    "minimize",
    "motion_from_genes",
    "pose_frames",
    "project",
    "talking_frames",
    "talking_svg",
    "wireframe_svg",
]
