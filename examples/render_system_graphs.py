"""Writes the Graphviz system graph of each diagram into diagrams/.

    python examples/render_system_graphs.py

The files (scene.dot, track.dot, park.dot, park_controller.dot, and
park_projected.dot, park_projected_controller.dot with ``perception.mode:
projected``) show the systems and their port connections as the builders
name them; render one
with ``dot -Tsvg diagrams/park.dot -o park.svg`` where Graphviz is installed.
"""

from push_servo.park.diagram import BuildParkDiagram
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import DIAGRAMS_DIR, load_scenario
from push_servo.track.diagram import BuildTrackDiagram


def main() -> None:
    scenario = load_scenario()
    graphs = {
        "scene": BuildSceneDiagram(scenario=scenario).diagram,
        "track": BuildTrackDiagram(
            scenario=load_scenario(filename=DIAGRAMS_DIR / "track.yaml")
        ).diagram,
    }
    park = BuildParkDiagram(scenario=scenario)
    graphs["park"] = park.diagram
    graphs["park_controller"] = park.controller
    projected = BuildParkDiagram(
        scenario=load_scenario(overrides=["perception.mode=projected"])
    )
    graphs["park_projected"] = projected.diagram
    graphs["park_projected_controller"] = projected.controller
    for name, diagram in graphs.items():
        path = DIAGRAMS_DIR / f"{name}.dot"
        path.write_text(diagram.GetGraphvizString(max_depth=1))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
