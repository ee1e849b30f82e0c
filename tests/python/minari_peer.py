"""Opens a `trainer export --format minari` dataset with the Minari package (PyPI) as its users do,
`minari.load_dataset(ID)` with MINARI_DATASETS_PATH set, iterates its episodes and prints what it found as
JSON for the Rust test: the spec's id and counts, the spaces, and per episode its id, length, return, the
terminations and truncations, the first and last observation and the shapes of the arrays."""
import json
import sys

import minari


def main(dataset_id):
    dataset = minari.load_dataset(dataset_id)
    episodes = []
    for episode in dataset.iterate_episodes():
        episodes.append(
            {
                "id": int(episode.id),
                "length": len(episode),
                "return": float(episode.rewards.sum()),
                "rewards": episode.rewards.tolist(),
                "rewards_dtype": str(episode.rewards.dtype),
                "observations_shape": list(episode.observations.shape),
                "observations_dtype": str(episode.observations.dtype),
                "actions_shape": list(episode.actions.shape),
                "terminations": episode.terminations.tolist(),
                "truncations": episode.truncations.tolist(),
                "first_observation": episode.observations[0].tolist(),
                "last_observation": episode.observations[-1].tolist(),
                "local_observations_shape": list(episode.infos["local_observations"].shape),
            }
        )
    print(
        json.dumps(
            {
                "dataset_id": dataset.spec.dataset_id,
                "total_episodes": dataset.total_episodes,
                "total_steps": dataset.total_steps,
                "observation_shape": list(dataset.observation_space.shape),
                "action_low": float(dataset.action_space.low.min()),
                "action_high": float(dataset.action_space.high.max()),
                "episodes": episodes,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
