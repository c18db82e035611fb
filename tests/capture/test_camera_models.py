import numpy as np

from vdub_studio.capture.camera import TRACKER_VERTICAL_FOV_DEG, project_pose, project_tracker


def test_tracker_camera_centre_and_field_of_view():
    m = np.eye(4)[None].repeat(2, 0)
    m[:, 2, 3] = -50.0  # 50 cm in front of the camera
    half = 50.0 * np.tan(np.radians(TRACKER_VERTICAL_FOV_DEG) / 2)
    pts = np.array([[0.0, 0, 0], [0, half, 0], [half, 0, 0]])
    px = project_tracker(pts, m, 640, 480)
    np.testing.assert_allclose(px[0, 0], [320, 240])
    np.testing.assert_allclose(px[0, 1], [320, 0], atol=1e-9)  # top edge: y up in the camera
    np.testing.assert_allclose(px[0, 2], [320 + 240, 240], atol=1e-9)  # square pixels


def test_project_pose_matches_the_contract():
    rot = np.diag([1.0, -1.0, -1.0])[None]
    px = project_pose(np.array([[1.0, 2.0, 3.0]]), rot, np.array([10.0]), np.array([[100.0, 50.0, 0.0]]))
    np.testing.assert_allclose(px, [[[110.0, 30.0, -30.0]]])
