"""A single-agent gymnasium view of MAVSN: what ``gymnasium.make("MAVSN-v0")`` returns.

Everything (spaces, rewards, termination, options) is that of
:class:`~sb3_mavsn.envs.parallel.MAVSNParallelEnv` with one agent; use
:func:`sb3_mavsn.parallel_env` or :func:`sb3_mavsn.make_vec_env` for N > 1.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium

from sb3_mavsn.envs.parallel import MAVSNParallelEnv


class MAVSNEnv(gymnasium.Env):
    """One agent of the MAVSN task (see :mod:`sb3_mavsn.envs.parallel` for the full description)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if options.get("num_agents", 1) != 1:
            raise ValueError(
                f"num_agents is {options['num_agents']!r}; gymnasium ids are single-agent, "
                "use sb3_mavsn.parallel_env or sb3_mavsn.make_vec_env for several agents"
            )
        self._env = MAVSNParallelEnv(render_mode=render_mode, **options)
        self._agent = self._env.possible_agents[0]
        self.render_mode = render_mode
        self.observation_space = self._env.observation_space(self._agent)
        self.action_space = self._env.action_space(self._agent)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Draw a task from ``self.np_random`` (or take ``options["task_index"]``) and start it."""
        super().reset(seed=seed)
        index = (options or {}).get("task_index")
        if index is None:
            index = int(self.np_random.integers(self._env.num_tasks))
        observations, infos = self._env.reset(options={"task_index": index})
        return observations[self._agent], infos[self._agent]

    def step(self, action: int) -> tuple[dict, float, bool, bool, dict]:
        observations, rewards, terms, truncs, infos = self._env.step({self._agent: action})
        a = self._agent
        return observations[a], rewards[a], terms[a], truncs[a], infos[a]

    def render(self) -> Any:
        return self._env.render()

    def close(self) -> None:
        self._env.close()
