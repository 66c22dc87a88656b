"""Render the README's animation: SUPERball rolling under the hand-engineered gait.

    python docs/make_media.py --seconds 24 --out docs/media/rolling.gif

Runs SuperBall-v0 headless (PyBullet's TinyRenderer, camera following the robot) and writes an
animated GIF with Pillow; one frame per control step (0.1 s), played at real time.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

import envs  # noqa: F401  (registers SuperBall-v0)
from sb3_mdgps.agents.base import OPEN_LOOP_ENV_KWARGS
from sb3_mdgps.agents.hand_engineered import PunctuatedRollingAgent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=24.0)
    parser.add_argument("--face", type=int, default=0)
    parser.add_argument("--size", type=int, nargs=2, default=(360, 240), metavar=("W", "H"))
    parser.add_argument("--out", type=Path, default=Path("docs/media/rolling.gif"))
    args = parser.parse_args()

    env = gym.make(
        "SuperBall-v0", render_mode="rgb_array", render_width=args.size[0],
        render_height=args.size[1], **OPEN_LOOP_ENV_KWARGS,
    )
    agent = PunctuatedRollingAgent()
    obs, info = env.reset(seed=0, options={"face": args.face})
    frames, state, start = [env.render()], None, np.array([True])
    for _ in range(round(args.seconds / 0.1)):
        action, state = agent.predict(obs, state=state, episode_start=start)
        start = np.array([False])
        obs, _, _, _, info = env.step(action)
        frames.append(env.render())
    env.close()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE) for f in frames]
    images[0].save(args.out, save_all=True, append_images=images[1:], duration=100, loop=0)
    print(f"{len(frames)} frames, {info['distance']:.2f} m along the heading -> {args.out}")


if __name__ == "__main__":
    main()
