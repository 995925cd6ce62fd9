"""The mission verbs' ground station: a QGroundControl .plan uploaded to a MAVLink vehicle with
MAVSDK's MissionRaw, armed and started, followed (progress, photos to a run folder with EXIF)
and downloaded back to a .plan.

Modules: ``plan_file`` (checking and writing .plan files), ``link`` (:class:`MissionLink`:
connect, upload, start, status, download), ``follow`` (:func:`follow_mission`).
"""
