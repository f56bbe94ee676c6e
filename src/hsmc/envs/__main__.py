"""``python -m hsmc.envs [--frame PATH]``: Gymnasium's ``check_env`` on every environment
(normalized actions, both render modes checked, every warning counted), and optionally the
pendubot's first frame of ``render_mode="rgb_array"`` at the paper's x(0) as a PNG."""

from __future__ import annotations

import argparse
import sys
import warnings


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame", help="write the pendubot's rendered frame to this PNG")
    args = parser.parse_args(argv)
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from . import ENV_IDS

    failed = 0
    for eid in ENV_IDS:
        env = gym.make(eid, t_final=0.05, normalize_action=True, render_mode="rgb_array",
                       max_episode_steps=50)  # fmt: skip
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        failed += bool(caught)
        print(f"{eid}: check_env passed, {len(caught)} warnings")
        for w in caught:
            print(f"  {w.message}")
    if args.frame:
        import matplotlib.image as mpimg

        from ..control import paper_x0

        env = gym.make("hsmc/Pendubot-v0", render_mode="rgb_array")
        env.reset(options={"x0": list(paper_x0("pendubot"))})
        mpimg.imsave(args.frame, env.render())
        print(f"wrote {args.frame}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
