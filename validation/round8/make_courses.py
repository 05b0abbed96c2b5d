"""Write the eighth round of courses: obstacles laid out by rules of their own, not by the
course families' generator (only the UAVs, the leader and the formation come from
``generate_course_text``), on seeds no code was tuned on.

    python validation/round8/make_courses.py          # rewrites validation/round8/*.toml
    swarmpc sweep safety --courses validation/round8 --solvers apcmpio --workers 2 --out DIR

Set a (``r8_*``, 6 and 12 UAVs, seeds 801 and 802, 42 s at 8 m/s along +x):

- ``boxwall``: two walls 0.2-0.8 m thick built from boxes (piers, sills, lintels) around 1-3
  windows 6-14 m wide and 5-10 m tall, placed at random across y in [-64, 64] m: the
  leader's straight path mostly meets a pier, and the formation must find a window off it;
- ``yawedwall``: two ``wall`` obstacles yawed up to 30 deg with 1-3 openings, under a
  40 m ceiling;
- ``forest7`` / ``forest5``: trees of radius 0.5-3 m as dense as a 7 m / 5 m surface gap
  allows (rejection sampling, 4000 tries, over 190 m x 140 m), unlimited / half of them
  20-40 m tall; no corridor is kept free;
- ``headon``: 1-3 spheres or cylinders coming down the track at 2-8 m/s;
- ``drift``: 4-8 spheres and cylinders drifting at 0.5-3 m/s in any direction (spheres up to
  0.3 m/s vertically too), timed to cross the track;
- ``mix``: a 7 m-gap forest, a wall of boxes and 3 drifters.

Set b (``r8b_*``, seeds 811 and 812): moving boxes ("trucks", 3-6 m/s, yawed) across the
track with 6 and 12 UAVs, a wall sliding sideways at 0.5-1.5 m/s with a 12-20 m opening, a
forest at 12 m/s, 3 UAVs and 20 UAVs through a mixed course, and domes (hemispheres) under
drifting spheres.
"""

from __future__ import annotations

import argparse
import math
import random
import re
from pathlib import Path

from swarmpc.framework.io.courses import generate_course_text

HERE = Path(__file__).resolve().parent
WORKSPACE = "[workspace]\nz_min_m = 0.0\n"
CEILING = "z_max_m = 40.0\n"


def header(n: int, seed: int, name: str, desc: str, duration: float) -> str:
    """The UAVs, leader and formation of a generated ``movers`` course, renamed and retimed."""
    text = generate_course_text("movers", n, seed).split("[[obstacles]]")[0]
    text = re.sub(r'name = "[^"]*"', f'name = "{name}"', text, count=1)
    text = re.sub(r'description = "[^"]*"', f'description = "{desc}"', text, count=1)
    old = re.search(r"duration_s = ([0-9.]+)", text).group(1)  # type: ignore[union-attr]
    text = text.replace(f"duration_s = {old}", f"duration_s = {duration}", 1)
    return text.replace(f"t_end_s = {old}", f"t_end_s = {duration}")


def _velocity(vel: tuple[float, float, float] | None) -> str:
    return f"velocity_mps = [{vel[0]:.3f}, {vel[1]:.3f}, {vel[2]:.3f}]\n" if vel else ""


def box(name, x, y, hx, hy, z0, z1, yaw=0.0, vel=None) -> str:
    return (
        f'[[obstacles]]\nkind = "box"\nname = "{name}"\nx_m = {x:.3f}\ny_m = {y:.3f}\n'
        f"half_width_x_m = {hx:.3f}\nhalf_width_y_m = {hy:.3f}\nz_min_m = {z0:.3f}\n"
        f"z_max_m = {z1:.3f}\nyaw_deg = {yaw:.2f}\n" + _velocity(vel) + "\n"
    )


def cyl(name, x, y, r, h, vel=None) -> str:
    return (
        f'[[obstacles]]\nkind = "cylinder"\nname = "{name}"\nx_m = {x:.3f}\ny_m = {y:.3f}\n'
        f"radius_m = {r:.3f}\nheight_m = {h}\n" + _velocity(vel) + "\n"
    )


def sph(name, x, y, z, r, vel=None) -> str:
    return (
        f'[[obstacles]]\nkind = "sphere"\nname = "{name}"\nx_m = {x:.3f}\ny_m = {y:.3f}\n'
        f"z_m = {z:.3f}\nradius_m = {r:.3f}\n" + _velocity(vel) + "\n"
    )


def boxwall(rng: random.Random, tag: str, xw: float, thick: float, top: float) -> str:
    """A wall across y in [-90, 90] m at x = xw built of boxes around 1-3 windows."""
    ys = sorted(rng.sample(range(-60, 61, 20), rng.randint(1, 3)))
    wins = []
    for yc in ys:
        w, h, zc = rng.uniform(6, 14), rng.uniform(5, 10), rng.uniform(11, 19)
        wins.append((yc + rng.uniform(-4, 4), w, zc, h))
    out, edge, t = [], -90.0, thick / 2
    for i, (yc, w, zc, h) in enumerate(wins):
        a, b = yc - w / 2, yc + w / 2
        out.append(box(f"{tag} pier {i}", xw, (edge + a) / 2, t, (a - edge) / 2, 0, top))
        out.append(box(f"{tag} sill {i}", xw, yc, t, w / 2, 0, zc - h / 2))
        out.append(box(f"{tag} lintel {i}", xw, yc, t, w / 2, zc + h / 2, top))
        edge = b
    out.append(box(f"{tag} pier end", xw, (edge + 90) / 2, t, (90 - edge) / 2, 0, top))
    return "".join(out)


def wallkind(rng: random.Random, tag: str, xw: float, thick: float, top: float, yaw: float) -> str:
    """A 200 m ``wall`` across the track at x = xw, yawed by ``yaw`` deg, 1-3 openings."""
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    x0, y0, x1, y1 = xw + s * 100.0, -c * 100.0, xw - s * 100.0, c * 100.0
    text = (
        f'[[obstacles]]\nkind = "wall"\nname = "{tag}"\nx0_m = {x0:.3f}\ny0_m = {y0:.3f}\n'
        f"x1_m = {x1:.3f}\ny1_m = {y1:.3f}\nthickness_m = {thick:.3f}\nz_min_m = 0.0\n"
        f"z_max_m = {top:.3f}\n"
    )
    for st in sorted(rng.sample(range(40, 151, 22), rng.randint(1, 3))):
        w, h, zc = rng.uniform(6, 14), rng.uniform(5, 10), rng.uniform(11, 19)
        text += (
            f"\n[[obstacles.openings]]\nstart_m = {st:.3f}\nend_m = {st + w:.3f}\n"
            f"z_min_m = {zc - h / 2:.3f}\nz_max_m = {zc + h / 2:.3f}\n"
        )
    return text + "\n"


def forest(rng, tag, gap, x0=60, x1=250, half=70, inf=True, tries=4000) -> str:
    """Trees of radius 0.5-3 m at least ``gap`` m apart (surface to surface)."""
    trees: list[tuple[float, float, float]] = []
    for _ in range(tries):
        r, x, y = rng.uniform(0.5, 3.0), rng.uniform(x0, x1), rng.uniform(-half, half)
        if all(math.hypot(x - a, y - b) - r - q >= gap for a, b, q in trees):
            trees.append((x, y, r))
    return "".join(
        cyl(
            f"{tag} {i}",
            x,
            y,
            r,
            "inf" if inf or rng.random() < 0.5 else round(rng.uniform(20, 40), 2),
        )
        for i, (x, y, r) in enumerate(trees)
    )


def headon(rng: random.Random, n: int) -> str:
    out = []
    for i in range(n):
        v, x, y = rng.uniform(2, 8), rng.uniform(180, 320), rng.uniform(-10, 10)
        if rng.random() < 0.5:
            z, r = rng.uniform(10, 20), rng.uniform(3, 8)
            out.append(sph(f"head-on {i}", x, y, z, r, (-v, rng.uniform(-0.5, 0.5), 0)))
        else:
            r = rng.uniform(2, 6)
            out.append(cyl(f"head-on {i}", x, y, r, "inf", (-v, rng.uniform(-0.5, 0.5), 0)))
    return "".join(out)


def drifters(rng: random.Random, n: int) -> str:
    """Obstacles drifting through a point of the track at the time the leader passes it."""
    out = []
    for i in range(n):
        t = rng.uniform(6, 30)
        sp, ang = rng.uniform(0.5, 3.0), rng.uniform(0, 2 * math.pi)
        vx, vy, vz = sp * math.cos(ang), sp * math.sin(ang), rng.uniform(-0.3, 0.3)
        x, y = 8.0 * t - vx * t + rng.uniform(-5, 5), -vy * t + rng.uniform(-5, 5)
        if math.hypot(x, y) < 40:
            x += 40
        if rng.random() < 0.6:
            out.append(sph(f"drifter {i}", x, y, 15 - vz * t, rng.uniform(3, 7), (vx, vy, vz)))
        else:
            out.append(cyl(f"drifter {i}", x, y, rng.uniform(2, 5), "inf", (vx, vy, 0.0)))
    return "".join(out)


def trucks(rng: random.Random, n: int) -> str:
    """Yawed boxes driving across the track at 3-6 m/s."""
    out = []
    for i in range(n):
        t, sp, side = rng.uniform(6, 28), rng.uniform(3, 6), rng.choice((-1, 1))
        ang = math.radians(rng.uniform(-30, 30))
        vx, vy = sp * math.sin(ang), -side * sp * math.cos(ang)
        x, y = 8.0 * t - vx * t, -vy * t
        hx, hy, top = rng.uniform(2, 5), rng.uniform(4, 10), rng.uniform(8, 25)
        yaw = math.degrees(math.atan2(vy, vx)) - 90 + rng.uniform(-10, 10)
        out.append(box(f"truck {i}", x, y, hx, hy, 0, top, yaw=yaw, vel=(vx, vy, 0)))
    return "".join(out)


def sliding_wall(rng: random.Random, xw: float) -> str:
    """A wall across the track sliding sideways with one 12-20 m opening."""
    v = rng.uniform(0.5, 1.5) * rng.choice((-1, 1))
    st, w = rng.uniform(80, 100), rng.uniform(12, 20)
    return (
        f'[[obstacles]]\nkind = "wall"\nname = "sliding"\nx0_m = {xw:.3f}\ny0_m = -100.0\n'
        f"x1_m = {xw:.3f}\ny1_m = 100.0\nthickness_m = 0.5\nz_min_m = 0.0\nz_max_m = 40.0\n"
        f"velocity_mps = [0.0, {v:.3f}, 0.0]\n\n[[obstacles.openings]]\nstart_m = {st:.3f}\n"
        f"end_m = {st + w:.3f}\nz_min_m = 8.0\nz_max_m = 22.0\n\n"
    )


def domes(rng: random.Random, n: int) -> str:
    return "".join(
        f'[[obstacles]]\nkind = "hemisphere"\nname = "dome {i}"\nx_m = {rng.uniform(60, 260):.3f}\n'
        f"y_m = {rng.uniform(-40, 40):.3f}\nz_m = 0.0\nradius_m = {rng.uniform(8, 22):.3f}\n\n"
        for i in range(n)
    )


def obstacles_a(fam: str, rng: random.Random) -> str:
    """The obstacles of a set-a course (module docstring), drawn from ``rng``."""
    if fam == "boxwall":
        first = boxwall(rng, "wall A", rng.uniform(90, 130), rng.uniform(0.2, 0.8), 35)
        return first + boxwall(rng, "wall B", rng.uniform(190, 230), rng.uniform(0.2, 0.8), 35)
    if fam == "yawedwall":
        out = ""
        for tag, lo, hi in (("wall A", 90, 130), ("wall B", 200, 240)):
            xw, thick = rng.uniform(lo, hi), rng.uniform(0.2, 0.8)
            out += wallkind(rng, tag, xw, thick, 40, rng.uniform(-30, 30))
        return out
    if fam == "forest7":
        return forest(rng, "tree", 7.0)
    if fam == "forest5":
        return forest(rng, "tree", 5.0, inf=False)
    if fam == "headon":
        return headon(rng, rng.randint(1, 3))
    if fam == "drift":
        return drifters(rng, rng.randint(4, 8))
    trees = forest(rng, "tree", 8.0, x0=60, x1=130)  # "mix"
    return trees + boxwall(rng, "wall", 180, 0.4, 35) + drifters(rng, 3)


def obstacles_b(fam: str, n: int, rng: random.Random) -> str:
    """The obstacles of a set-b course (module docstring), drawn from ``rng``."""
    if fam == "trucks":
        return trucks(rng, rng.randint(2, 4))
    if fam == "slidingwall":
        return sliding_wall(rng, rng.uniform(140, 180))
    if fam == "fastforest":
        return forest(rng, "tree", 7.0)
    if fam == "mix" and n == 3:
        trees = forest(rng, "tree", 6.0, x0=60, x1=140)
        return trees + boxwall(rng, "wall", 190, 0.3, 35) + drifters(rng, 3)
    if fam == "mix":
        return forest(rng, "tree", 9.0, x0=60, x1=140) + drifters(rng, 4) + domes(rng, 3)
    return domes(rng, 8) + drifters(rng, 3)  # "domes"


def set_a(out: Path) -> list[str]:
    names = []
    for seed in (801, 802):
        for n in (6, 12):
            rng = random.Random(seed * 100 + n)
            for fam in ("boxwall", "yawedwall", "forest7", "forest5", "headon", "drift", "mix"):
                name = f"r8_{fam}_{n}_s{seed}"
                text = header(n, seed, name, f"round 8 {fam}, {n} UAVs, seed {seed}", 42.0)
                text += obstacles_a(fam, rng) + WORKSPACE + (CEILING if fam == "yawedwall" else "")
                (out / f"{name}.toml").write_text(text)
                names.append(name)
    return names


def set_b(out: Path) -> list[str]:
    names = []
    for seed in (811, 812):
        rng = random.Random(seed)
        for n, fam in (
            (6, "trucks"),
            (12, "trucks"),
            (6, "slidingwall"),
            (6, "fastforest"),
            (3, "mix"),
            (20, "mix"),
            (6, "domes"),
        ):
            name = f"r8b_{fam}_{n}_s{seed}"
            text = header(n, seed, name, f"round 8b {fam}, {n} UAVs, seed {seed}", 42.0)
            if fam == "fastforest":
                text = text.replace("v_mps = 8.0", "v_mps = 12.0")
            text += obstacles_b(fam, n, rng) + WORKSPACE + (CEILING if fam == "slidingwall" else "")
            (out / f"{name}.toml").write_text(text)
            names.append(name)
    return names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="directory (default: this one)")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    for name in set_a(out) + set_b(out):
        print(out / f"{name}.toml")


if __name__ == "__main__":
    main()
