"""The default Rerun layout of an episode: map on the left; cameras, plots and events on the right.

The map view shows the trajectory's whole history up to the time cursor (a visible-time-range
override on ``/map/trajectory``: one segment is logged per step), everything else at the cursor.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from uav_lerobot.viz.logger import (
    CAMERA_DEPTH,
    CAMERA_SEMANTIC,
    EGOCENTRIC,
    EVENTS,
    MAP_TRAJECTORY,
    PLOT_COVERAGE,
    PLOT_REWARD,
    SIM_TIME,
    STEP,
)


def _history() -> rrb.VisibleTimeRanges:
    """From the start of every timeline up to the cursor."""
    return rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                timeline,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            )
            for timeline in (STEP, SIM_TIME)
        ]
    )


def episode_blueprint() -> rrb.Blueprint:
    """Map (plan, world grid, trajectory, drone) | cameras and egocentric map over action,
    reward and coverage plots and the event log."""
    cameras = rrb.Horizontal(
        rrb.Spatial2DView(origin=CAMERA_DEPTH, name="depth"),
        rrb.Spatial2DView(origin=CAMERA_SEMANTIC, name="semantic"),
        rrb.Spatial2DView(origin=EGOCENTRIC, name="egocentric map"),
    )
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="/plots/action", name="action"),
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=PLOT_REWARD, name="reward"),
            rrb.TimeSeriesView(origin=PLOT_COVERAGE, name="coverage"),
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/map", name="map", overrides={MAP_TRAJECTORY: _history()}),
            rrb.Vertical(
                cameras,
                plots,
                rrb.TextLogView(origin=EVENTS, name="events"),
                row_shares=[1.0, 2.0, 1.0],
            ),
            column_shares=[3.0, 2.0],
        ),
        rrb.TimePanel(timeline=STEP, fps=4.0),
        collapse_panels=False,
    )
