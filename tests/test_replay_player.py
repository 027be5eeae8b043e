"""What a replay shows as it plays: the ghost only where it differs from the arm, the
caption below the view with the time, the player, and a floor under the arm."""

from __future__ import annotations

import numpy as np
import pytest
import replay_probe

from rnc.sim.conditions import Conditions
from rnc.sim.disturbances import LoadChange
from rnc.studies.runs import RunSpec, execute
from rnc.urdf.catalog import load_robot
from rnc.viz.replay import export_html


@pytest.fixture(scope="module")
def ur5_quintic():
    """UR5's default quintic move, past its settling: the arm on its reference at the end."""
    robot = load_robot("ur5")
    return robot, execute(robot, RunSpec(duration=2.5)).rollout


def _caption_text(page):
    return page.inner_text("#rnc-caption")


def test_the_ghost_leaves_an_arm_on_its_reference_its_own_colours(browser, ur5_quintic,
                                                                  tmp_path):
    robot, rollout = ur5_quintic
    pages = [export_html(rollout, tmp_path / f"{ghost}.html", robot, fps=10, ghost=ghost).path
             for ghost in (True, False)]
    images, hidden = [], None
    for path in pages:
        context, page = replay_probe.open_page(browser, path)
        try:
            view = page.evaluate("viewer.renderer.domElement.clientHeight")
            images.append(replay_probe.screenshot(page, rollout.duration)[:view])
            if hidden is None:
                hidden = page.evaluate("""() => Object.values(viewer.scene_tree.children
                  .meshcat.children.reference.children.visuals.children)
                  .map(node => node.object.visible)""")
        finally:
            context.close()
    assert hidden and not any(hidden)  # every ghost visual is on the arm: none drawn
    shown, bare = images
    # The same view with and without a ghost (the captions differ): no mint-green arm, no
    # z-fighting speckles.
    assert np.abs(shown - bare).max(axis=-1).mean() < 1e-3
    assert (np.abs(shown - bare).max(axis=-1) > 0.1).sum() < 20


def test_the_caption_says_what_the_run_was_below_the_view(browser, tmp_path):
    robot = load_robot("table1")
    spec = RunSpec(reference="step", duration=1.0, noise=0.5, gains="paper",
                   loads=(LoadChange("link3", 3.0, 0.5),),
                   conditions=Conditions(coulomb=0.2, sensor_delay=1))
    rollout = execute(robot, spec).rollout
    path = export_html(rollout, tmp_path / "r.html", robot, fps=10, title="a step").path
    context, page = replay_probe.open_page(browser, path, size=(640, 480))
    try:
        text = _caption_text(page)
        view = page.evaluate("""() => {
          const canvas = viewer.renderer.domElement.getBoundingClientRect();
          const caption = document.getElementById("rnc-caption").getBoundingClientRect();
          return {bottom: canvas.bottom, top: caption.top, height: window.innerHeight};
        }""")
    finally:
        context.close()
    for part in ("a step", "robot table1 (3 joints)", "controller nc", "gains paper",
                 "reference step", "noise A_WN 0.5 N m", "load link3 -> 3 kg at 0.5 s",
                 "coulomb 0.2 N m", "sensor_delay 1 periods", "t_f 1 s, dt 0.001 s",
                 f"status {rollout.status}", "final error", "rad (max over joints)",
                 "settling", "green ghost", "red: end-effector path", "t = "):
        assert part in text, (part, text)
    # Below the view, which ends where it starts: the caption never covers the arm.
    assert view["bottom"] <= view["top"] + 1 and view["top"] < view["height"]


def test_the_time_shown_follows_the_animation(browser, tmp_path):
    robot = load_robot("table1")
    rollout = execute(robot, RunSpec(reference="step", duration=2.0)).rollout
    path = export_html(rollout, tmp_path / "r.html", robot, fps=10).path
    context, page = replay_probe.open_page(browser, path)
    try:
        replay_probe.projected_box(page, 0.5)  # pauses, seeks (as meshcat's slider does)
        assert page.inner_text("#rnc-time") == "t = 0.50 s of 2.00 s"
        assert page.input_value("#rnc-scrub") == "0.5"
        assert page.inner_text("#rnc-play") == "play"
        page.fill("#rnc-scrub", "1.25")  # the page's own slider
        assert page.inner_text("#rnc-time") == "t = 1.25 s of 2.00 s"
        moved = page.evaluate("viewer.animator.actions[0].time")
        assert moved == pytest.approx(1.25)
        page.click("#rnc-play")
        # The label and the time read in the same frame as the playing state: a slow
        # machine may reach the end (and show "play" again) between two separate reads.
        label, shown = page.wait_for_function("""() => viewer.animator.playing
            && window.rncPlayer.time() > 1.4 && [
              document.getElementById("rnc-play").innerText,
              document.getElementById("rnc-time").innerText]""", timeout=10_000).json_value()
        assert label == "pause"
        assert 1.25 < float(shown.split()[2]) <= 2.0
        page.wait_for_function("!viewer.animator.playing", timeout=10_000)
        assert page.inner_text("#rnc-time") == "t = 2.00 s of 2.00 s"
        page.click("#rnc-play")  # at the end: from the start again
        page.wait_for_function("viewer.animator.playing", timeout=10_000)
        assert float(page.inner_text("#rnc-time").split()[2]) < 1.0
    finally:
        context.close()


_FLOOR = """(visible) => {
  viewer.set_property(["Floor"], "visible", visible);
  const floor = viewer.scene_tree.find(["Floor"]).object;
  const grid = viewer.scene_tree.find(["Grid"]).object;
  const base = new MeshCat.THREE.Vector3();
  floor.getWorldPosition(base);
  base.project(viewer.camera);
  viewer.set_dirty();
  const canvas = viewer.renderer.domElement;
  return {base: [base.x, base.y], grid: grid.visible,
          size: [canvas.clientWidth, canvas.clientHeight]};
}"""


@pytest.mark.parametrize("name", ["table1", "panda"])
def test_a_floor_is_drawn_around_the_base(browser, tmp_path, name):
    robot = load_robot(name)
    rollout = execute(robot, RunSpec(reference="step", duration=0.3)).rollout
    path = export_html(rollout, tmp_path / "r.html", robot, fps=10).path
    context, page = replay_probe.open_page(browser, path)
    try:
        images = []
        for visible in (True, False):
            found = page.evaluate(_FLOOR, visible)
            images.append(replay_probe.screenshot(page, 0.0))
    finally:
        context.close()
    assert not found["grid"]  # meshcat's 20 m grid, a far band in a headless browser
    floor = np.abs(images[0] - images[1]).max(axis=-1) > 0.03
    # The base's pixel (the view is the page's top, above the caption).
    width, height = found["size"]
    x = int((found["base"][0] + 1) / 2 * width)
    y = int((1 - found["base"][1]) / 2 * height)
    around = floor[max(0, y - 80):y + 80, max(0, x - 120):x + 120]
    assert around.mean() > 0.2, around.mean()  # the floor is there, round the base
    # Floor below the base as well as behind it: it lies under the arm, not above it.
    assert floor[y + 10:y + 80, max(0, x - 120):x + 120].mean() > 0.2
