"""EXIF and drone-dji XMP metadata of a still: the camera, time, WGS84 position and orientation
that photogrammetry software reads from a JPEG (EXIF 2.32 tag numbers, named as the standard)."""

from __future__ import annotations

from datetime import UTC, datetime
from fractions import Fraction

from PIL import Image, TiffImagePlugin

from orbitscan.core.camera import CameraSpec

__all__ = [
    "TAG_EXIF_IFD",
    "TAG_FOCAL_35MM",
    "TAG_FOCAL_LENGTH",
    "TAG_FP_UNIT",
    "TAG_FP_XRES",
    "TAG_FP_YRES",
    "TAG_PIXEL_X",
    "TAG_PIXEL_Y",
    "camera_exif",
    "drone_xmp",
]

XMP_NS_DJI = "http://www.dji.com/drone-dji/1.0/"

TAG_MAKE, TAG_MODEL, TAG_SOFTWARE, TAG_DATETIME = 0x010F, 0x0110, 0x0131, 0x0132
TAG_EXIF_IFD, TAG_GPS_IFD = 0x8769, 0x8825
TAG_EXPOSURE_TIME, TAG_DATETIME_ORIGINAL, TAG_SUBSEC_ORIGINAL = 0x829A, 0x9003, 0x9291
TAG_OFFSET_TIME_ORIGINAL, TAG_FOCAL_LENGTH = 0x9011, 0x920A
TAG_PIXEL_X, TAG_PIXEL_Y, TAG_FOCAL_35MM = 0xA002, 0xA003, 0xA405
TAG_FP_XRES, TAG_FP_YRES, TAG_FP_UNIT = 0xA20E, 0xA20F, 0xA210
GPS_VERSION, GPS_LAT_REF, GPS_LAT, GPS_LON_REF, GPS_LON = 0, 1, 2, 3, 4
GPS_ALT_REF, GPS_ALT, GPS_TIME, GPS_MAP_DATUM, GPS_DATE = 5, 6, 7, 18, 29


def _rational(value: float, max_den: int = 1_000_000) -> TiffImagePlugin.IFDRational:
    f = Fraction(value).limit_denominator(max_den)
    return TiffImagePlugin.IFDRational(f.numerator, f.denominator)


def _dms(value_deg: float) -> tuple[TiffImagePlugin.IFDRational, ...]:
    """Degrees -> EXIF (deg, min, sec) rationals; seconds to 1e-5" (0.3 mm)."""
    v = abs(value_deg)
    d = int(v)
    m = int((v - d) * 60.0)
    s = (v - d - m / 60.0) * 3600.0
    return (
        TiffImagePlugin.IFDRational(d, 1),
        TiffImagePlugin.IFDRational(m, 1),
        TiffImagePlugin.IFDRational(round(s * 100_000), 100_000),
    )


def camera_exif(
    spec: CameraSpec,
    *,
    width_px: int,
    height_px: int,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    when: datetime,
    exposure_s: float,
) -> Image.Exif:
    """EXIF of one still: make, model, time (with milliseconds, UTC), exposure, focal length,
    35 mm focal and focal-plane resolution (so that tools get the focal in pixels), and the GPS
    position (WGS84, altitude above the ellipsoid in m)."""
    exif = Image.Exif()
    stamp = when.strftime("%Y:%m:%d %H:%M:%S")
    exif[TAG_MAKE] = spec.make
    exif[TAG_MODEL] = spec.model
    exif[TAG_SOFTWARE] = "orbitscan"
    exif[TAG_DATETIME] = stamp
    sub = exif.get_ifd(TAG_EXIF_IFD)
    sub[TAG_DATETIME_ORIGINAL] = stamp
    sub[TAG_SUBSEC_ORIGINAL] = f"{when.microsecond // 1000:03d}"
    sub[TAG_OFFSET_TIME_ORIGINAL] = "+00:00"
    if exposure_s > 0:
        sub[TAG_EXPOSURE_TIME] = _rational(exposure_s)
    sub[TAG_FOCAL_LENGTH] = _rational(spec.focal_mm, 10_000)
    sub[TAG_FOCAL_35MM] = round(spec.focal_35mm)
    sub[TAG_PIXEL_X] = width_px
    sub[TAG_PIXEL_Y] = height_px
    # Focal-plane resolution lets tools turn the mm focal into pixels at this resolution.
    sub[TAG_FP_XRES] = _rational(width_px / spec.sensor_width_mm, 10_000)
    sub[TAG_FP_YRES] = _rational(height_px / spec.sensor_height_mm, 10_000)
    sub[TAG_FP_UNIT] = 4  # millimetres
    gps = exif.get_ifd(TAG_GPS_IFD)
    gps[GPS_VERSION] = b"\x02\x03\x00\x00"
    gps[GPS_LAT_REF] = "N" if lat_deg >= 0 else "S"
    gps[GPS_LAT] = _dms(lat_deg)
    gps[GPS_LON_REF] = "E" if lon_deg >= 0 else "W"
    gps[GPS_LON] = _dms(lon_deg)
    gps[GPS_ALT_REF] = b"\x00" if alt_m >= 0 else b"\x01"
    gps[GPS_ALT] = _rational(abs(alt_m), 10_000)
    utc = when.astimezone(UTC)
    gps[GPS_TIME] = (
        TiffImagePlugin.IFDRational(utc.hour, 1),
        TiffImagePlugin.IFDRational(utc.minute, 1),
        _rational(utc.second + utc.microsecond / 1e6, 1000),
    )
    gps[GPS_DATE] = utc.strftime("%Y:%m:%d")
    gps[GPS_MAP_DATUM] = "WGS-84"
    return exif


def _signed_heading(heading_deg: float) -> float:
    """Compass heading in [0, 360) -> DJI's (-180, 180]."""
    return heading_deg - 360.0 if heading_deg > 180.0 else heading_deg


def drone_xmp(
    *,
    alt_m: float,
    rel_alt_m: float,
    camera_heading_deg: float,
    gimbal_pitch_deg: float,
    flight_heading_deg: float,
    flight_pitch_deg: float,
    flight_roll_deg: float,
) -> bytes:
    """An XMP packet with DJI's drone-dji tags (angles in degrees, headings as DJI's signed
    (-180, 180], altitudes in m), which ODM and Metashape read for the orientation."""
    fields = {
        "AbsoluteAltitude": alt_m,
        "RelativeAltitude": rel_alt_m,
        "GimbalRollDegree": 0.0,
        "GimbalYawDegree": _signed_heading(camera_heading_deg),
        "GimbalPitchDegree": gimbal_pitch_deg,
        "FlightRollDegree": flight_roll_deg,
        "FlightYawDegree": _signed_heading(flight_heading_deg),
        "FlightPitchDegree": flight_pitch_deg,
    }
    attrs = "\n".join(f'   drone-dji:{k}="{v:+.2f}"' for k, v in fields.items())
    return (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>\n'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">\n'
        ' <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">\n'
        '  <rdf:Description rdf:about=""\n'
        f'   xmlns:drone-dji="{XMP_NS_DJI}"\n'
        f"{attrs}/>\n"
        " </rdf:RDF>\n"
        "</x:xmpmeta>\n"
        '<?xpacket end="w"?>'
    ).encode()
