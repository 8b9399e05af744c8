"""``grocery_shopping``: bag the groceries from the shelf, carry the bag to the table behind, set it down.

The scene is the robot task's (:class:`lerobot_emma.envs.tasks.GroceryShopping`): the person stands where the robot
starts, facing the shelf.

1. ``grab_pouch_and_chips`` (manipulation): the left hand takes the juice pouch, the right hand the chip bag, at once.
2. ``bag_pouch_and_chips`` (manipulation): both lowered into the shopping bag's near half, let go.
3. ``pick_popcorn`` (manipulation): both hands take the popcorn bag by its two front seams and lift it.
4. ``bag_popcorn`` (manipulation): lowered into the bag's far half, let go.
5. ``lift_bag`` (manipulation): both hands take the bag's straps, lift it and bring it close to the body.
6. ``walk_to_table`` (navigation): a back step turning a quarter round, a walk round a corner to the back table.
7. ``place_bag`` (manipulation): the bag set down on the table, the hands back to the sides.

Products and bag are held rigidly (:mod:`lerobot_emma.human_sim.holding`); a product let go in the bag rides in it.
Ground truth: each object's position per frame and its holder.
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.envs import scene as task_scene
from lerobot_emma.envs.tasks import IN_BAG_XY
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.holding import BOTH, HOLDERS, LEFT, RIGHT, CarryingScript
from lerobot_emma.human_sim.locomotion import walk
from lerobot_emma.human_sim.motion import (
    MANIPULATION,
    NAVIGATION,
    Keyframes,
    MotionState,
    SceneContext,
    Segment,
    TaskTruth,
    register_motion,
    rz,
    to_body_frame,
)

__all__ = ["GroceryShoppingMotion"]

BAG = "shopping_bag"
STANCE_FROM_SHELF = 0.45  # body centre to the shelf's main board front edge
STANCE_FROM_TABLE = 0.3  # body centre to the back table's near edge while setting the bag down
BAG_CARRY_X, BAG_CARRY_Z = 0.18, 0.92  # the carried bag's straps (body frame): up against the belly, not swinging


@register_motion("grocery_shopping")
class GroceryShoppingMotion(CarryingScript):
    """The scripted grocery_shopping behaviour for one scene (see the module docstring)."""

    carried = (BAG, *task_scene.PRODUCTS)  # the bag first: the products ride in it

    def __init__(
        self,
        objects: dict[str, np.ndarray],
        grasps: dict[str, np.ndarray],
        shelf: tuple[float, float],
        table: tuple[float, float],
        rng: np.random.Generator,
        config: HumanDemoConfig,
    ):
        super().__init__(config, rng)
        self._start_objects(objects)
        self.grasps = grasps  # world grasp points: products, popcorn seams, bag straps
        self.stance = np.array([shelf[0] - STANCE_FROM_SHELF, shelf[1] + rng.uniform(-0.03, 0.03), 0.0])
        edge = table[0] + task_scene.TABLE_HALF[0]
        self.table_stance = np.array([edge + STANCE_FROM_TABLE, table[1], math.pi])
        self.bag_target = np.array([edge - 0.22, table[1], task_scene.BACK_TABLE_HEIGHT])
        self._glance = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.4))
        self._script()

    @classmethod
    def from_scene(cls, scene: SceneContext) -> GroceryShoppingMotion:
        model, data = scene.model, scene.data
        names = (BAG, *task_scene.PRODUCTS)
        objects = {n: np.concatenate([data.xpos[model.body(n).id], data.xquat[model.body(n).id]]) for n in names}
        sites = ["juice_pouch_grasp", "chip_bag_grasp", *(f"popcorn_grasp_{s}" for s in ("left", "right"))]
        sites += [f"shopping_bag_handle_{s}" for s in ("left", "right")]
        return cls(
            objects=objects,
            grasps={name: data.site(name).xpos.copy() for name in sites},
            shelf=scene.layout.shelf,
            table=scene.layout.tables["back_table"],
            rng=scene.rng,
            config=scene.config,
        )

    def _script(self) -> None:
        k, body, g = Keyframes(), self.stance, self.grasps
        rest = {"lh": np.array([0.26, 0.2, 0.86]), "rh": np.array([0.27, -0.19, 0.9])}
        side = {"lh": np.array([0.03, 0.22, 0.84]), "rh": np.array([0.03, -0.22, 0.84])}
        pitch_shelf, pitch_bag, pitch_walk = 0.9, 1.1, 0.35
        bag = self.start[BAG]
        t = 0.0
        k.set(t, xy=body[:2], yaw=0.0, head=0.0, pitch=pitch_shelf, **rest)

        def local(world: np.ndarray) -> np.ndarray:
            return to_body_frame(world, body)

        def reach(t: float, palms: dict[str, np.ndarray], approach: float = 0.08) -> float:
            """Both hands from in front of and above their targets onto them."""
            t += 0.9
            k.set(t, **{h: local(p + (-approach, 0.0, 0.03)) for h, p in palms.items()})
            t += 0.5
            k.set(t, **{h: local(p) for h, p in palms.items()})
            return t

        def lower_into_bag(t: float, palms: dict[str, np.ndarray], names: dict[str, str]) -> float:
            """Carry the held products over their places in the bag, lower them onto its floor, let go, withdraw."""
            targets = {}
            for hand, name in names.items():
                spot = bag + (*IN_BAG_XY[name], task_scene.BAG_WALL + task_scene.PRODUCT_HALF[name][2])
                targets[hand] = palms[hand] + (spot - self.start[name])  # the palm keeps its offset to the product
            t += 1.0
            k.set(t, pitch=pitch_bag, **{h: local(p + (0.0, 0.0, 0.12)) for h, p in targets.items()})
            t += 0.8
            k.set(t, **{h: local(p) for h, p in targets.items()})
            for name in names.values():
                self._release(name, t + 0.15, on=BAG)
            t += 0.4
            k.set(t, **{h: local(p) for h, p in targets.items()})
            t += 0.6
            k.set(t, pitch=pitch_shelf, **{h: local(p + (-0.08, 0.0, 0.15)) for h, p in targets.items()})
            return t

        # 1. grab_pouch_and_chips: one hand each, at once
        palms = {"lh": g["juice_pouch_grasp"] - (0.03, 0.0, 0.0), "rh": g["chip_bag_grasp"] - (0.03, 0.0, 0.0)}
        t = reach(t + 0.5, palms)
        self._grab("juice_pouch", t + 0.15, LEFT, self.start["juice_pouch"] - palms["lh"], 0.0)
        self._grab("chip_bag", t + 0.15, RIGHT, self.start["chip_bag"] - palms["rh"], 0.0)
        t += 0.35
        k.set(t, **{h: local(p) for h, p in palms.items()})
        t += 0.6
        k.set(t, **{h: local(p + (0.0, 0.0, 0.06)) for h, p in palms.items()})
        self.segments.append(Segment("grab_pouch_and_chips", MANIPULATION, 0.0, t))
        # 2. bag_pouch_and_chips
        t0 = t
        t = lower_into_bag(t, palms, {"lh": "juice_pouch", "rh": "chip_bag"})
        self.segments.append(Segment("bag_pouch_and_chips", MANIPULATION, t0, t))
        # 3. pick_popcorn: by its seams, both hands
        t0 = t
        palms = {"lh": g["popcorn_grasp_left"] - (0.02, 0.0, 0.0), "rh": g["popcorn_grasp_right"] - (0.02, 0.0, 0.0)}
        t = reach(t, palms)
        self._grab("popcorn", t + 0.15, BOTH, self.start["popcorn"] - 0.5 * (palms["lh"] + palms["rh"]), 0.0)
        t += 0.35
        k.set(t, pitch=pitch_shelf, **{h: local(p) for h, p in palms.items()})
        t += 0.6
        k.set(t, **{h: local(p + (0.0, 0.0, 0.06)) for h, p in palms.items()})
        self.segments.append(Segment("pick_popcorn", MANIPULATION, t0, t))
        # 4. bag_popcorn
        t0 = t
        both = {"lh": palms["lh"], "rh": palms["rh"]}
        spot = bag + (*IN_BAG_XY["popcorn"], task_scene.BAG_WALL + task_scene.POPCORN_HALF[2])
        shift = spot - self.start["popcorn"]
        t += 1.0
        k.set(t, pitch=pitch_bag, **{h: local(p + shift + (0.0, 0.0, 0.12)) for h, p in both.items()})
        t += 0.8
        k.set(t, **{h: local(p + shift) for h, p in both.items()})
        self._release("popcorn", t + 0.15, on=BAG)
        t += 0.4
        k.set(t, **{h: local(p + shift) for h, p in both.items()})
        t += 0.6
        k.set(t, **{h: local(p + shift + (-0.08, 0.0, 0.15)) for h, p in both.items()})
        self.segments.append(Segment("bag_popcorn", MANIPULATION, t0, t))
        # 5. lift_bag: both straps, lifted, in close to the body
        t0 = t
        straps = {"lh": g["shopping_bag_handle_left"], "rh": g["shopping_bag_handle_right"]}
        t = reach(t, straps, approach=0.05)
        self._grab(BAG, t + 0.15, BOTH, bag - 0.5 * (straps["lh"] + straps["rh"]), 0.0)
        t += 0.35
        k.set(t, **{h: local(p) for h, p in straps.items()})
        t += 0.8
        lifted = {h: local(p + (0.0, 0.0, 0.15)) for h, p in straps.items()}
        k.set(t, **lifted)
        t += 0.7
        carried = {h: np.array([BAG_CARRY_X, p[1], BAG_CARRY_Z]) for h, p in lifted.items()}
        k.set(t, pitch=pitch_walk + 0.2, **carried)
        self.segments.append(Segment("lift_bag", MANIPULATION, t0, t))
        # 6. walk_to_table: a back step turning a quarter round, then a walk round the corner to the table (no turn
        # in place: the hugged bag would sweep round a still head)
        t0 = t
        k.set(t, xy=body[:2], yaw=0.0, head=0.0, **carried)
        side_sign = float(np.sign(self._glance))
        back = body[:2] - (0.35, 0.0)
        t += 1.0
        k.set(t, xy=back, yaw=side_sign * math.pi / 2, head=side_sign * math.pi / 2, pitch=pitch_walk, **carried)
        corner = back + (0.0, side_sign * 0.5)
        path = [back, corner, self.table_stance[:2]]
        t, yaw = walk(k, t, path, side_sign * math.pi / 2, side_sign * math.pi, self.config.walk_speed)
        self.segments.append(Segment("walk_to_table", NAVIGATION, t0, t))
        # 7. place_bag: out over the table, down onto it, let go
        t0 = t
        at_table = np.array([*self.table_stance[:2], yaw])
        turned = rz(np.array(yaw))  # the bag turned round with the body
        down = {h: to_body_frame(self.bag_target + turned @ (p - bag), at_table) for h, p in straps.items()}
        k.set(t, xy=self.table_stance[:2], yaw=yaw, head=yaw, **carried)
        t += 0.4
        k.set(t, pitch=pitch_shelf, **carried)
        t += 1.0
        k.set(t, **{h: p + (0.0, 0.0, 0.06) for h, p in down.items()})
        t += 0.6
        k.set(t, **down)
        self._release(BAG, t + 0.15)
        t += 0.4
        k.set(t, **down)
        t += 0.8
        k.set(t, pitch=pitch_walk + 0.2, **side)
        self.segments.append(Segment("place_bag", MANIPULATION, t0, t))
        self._finish(k, t)

    def truth(self, state: MotionState) -> TaskTruth:
        return TaskTruth(
            scene={"bag_target": self.bag_target},
            frames=self.carried_truth(state),
            legends={"holders": HOLDERS},
        )
