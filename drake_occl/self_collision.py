"""Which link pairs of a robot to exclude from collision checks, as MoveIt's Setup
Assistant decides it.

Drake already ignores a joint's parent and child ("adjacent"). Of the other
pairs, those in contact at the zero configuration ("default": a housing's
convex hull that holds its neighbour's flange) and those in contact in nearly
every sampled configuration ("always") would make every random pose invalid;
an SRDF's ``disable_collisions`` pairs are taken as they are. The robot's
collision geometry counts the way Drake collides it: meshes as convex hulls.
"""

import collections
import dataclasses
import xml.etree.ElementTree as ElementTree

import numpy as np

from drake_occl.errors import InputError
from drake_occl.poses import sampling_limits
from drake_occl.yaml_files import first_line

# Sampled configurations, and the share of them in contact that makes a pair "always".
SAMPLES = 1000
ALWAYS_SHARE = 0.95


@dataclasses.dataclass
class CollisionMatrix:
    """Link pairs (each a sorted (name, name) tuple) to filter, by reason."""

    default: set = dataclasses.field(default_factory=set)
    always: set = dataclasses.field(default_factory=set)
    srdf: set = dataclasses.field(default_factory=set)

    def pairs(self) -> list[tuple[str, str]]:
        """Every pair to filter, sorted."""
        return sorted(self.default | self.always | self.srdf)


def link_pairs_in_contact(plant, context, query_port) -> set[tuple[str, str]]:
    """The (link, link) pairs whose geometries penetrate at the context's positions."""
    query = query_port.Eval(context)
    inspector = query.inspector()
    pairs = set()
    for pair in query.ComputePointPairPenetration():
        a, b = (plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name()
                for g in (pair.id_A, pair.id_B))
        if a != b:
            pairs.add(tuple(sorted((a, b))))
    return pairs


def collision_matrix(plant, plant_context, instance, srdf_pairs=(), samples=SAMPLES, seed=0,
                     source="<robot>"):
    """The CollisionMatrix of one model instance of a finalized plant (connected to a
    SceneGraph), and the sampled positions ((samples, n) float64) it used."""
    query_port = plant.get_geometry_query_input_port()
    plant.SetPositions(plant_context, instance, plant.GetDefaultPositions(instance))
    matrix = CollisionMatrix(default=link_pairs_in_contact(plant, plant_context, query_port),
                             srdf={tuple(sorted(p)) for p in srdf_pairs})
    lo, hi = sampling_limits(plant, instance, source, "joints")
    rng = np.random.default_rng(seed)
    positions = rng.uniform(lo, hi, size=(samples, len(lo)))
    counts = collections.Counter()
    for q in positions:
        plant.SetPositions(plant_context, instance, q)
        counts.update(link_pairs_in_contact(plant, plant_context, query_port))
    matrix.always = {pair for pair, n in counts.items() if n >= ALWAYS_SHARE * samples}
    return matrix, positions


def srdf_disabled_pairs(path, link_names) -> list[tuple[str, str]]:
    """The ``<disable_collisions link1 link2>`` pairs of an SRDF, checked to name links."""
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise InputError(path, None, f"cannot read the SRDF: {first_line(error)}") from None
    pairs = []
    for i, element in enumerate(root.iter("disable_collisions")):
        pair = (element.get("link1"), element.get("link2"))
        for link in pair:
            if link not in link_names:
                raise InputError(path, f"disable_collisions[{i}]",
                                 f"unknown link '{link}' (the robot's links: {sorted(link_names)})")
        pairs.append(pair)
    return pairs
