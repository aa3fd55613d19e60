"""Small GPX and TCX documents for tests, written by hand from point lists."""
from __future__ import annotations


def _opt(tag, value):
    return "" if value is None else f"<{tag}>{value}</{tag}>"


def gpx_doc(*segments, route=False, extra="", head='<?xml version="1.0" encoding="UTF-8"?>\n'):
    """A GPX 1.1 document: each segment a list of (lat, lon, ele or None[, extensions xml])."""
    body = []
    for seg in segments:
        pts = []
        for p in seg:
            lat, lon, ele = p[:3]
            ext = f"<extensions>{p[3]}</extensions>" if len(p) > 3 and p[3] else ""
            tag = "rtept" if route else "trkpt"
            pts.append(f'<{tag} lat="{lat}" lon="{lon}">{_opt("ele", ele)}{ext}</{tag}>')
        body.append(("<rte>{}</rte>" if route else "<trkseg>{}</trkseg>").format("".join(pts)))
    inner = "".join(body) if route else f"<trk><name>test</name>{''.join(body)}</trk>"
    return (f'{head}<gpx version="1.1" creator="pacing tests" xmlns="http://www.topografix.com/GPX/1/1">'
            f"{extra}{inner}</gpx>")


def tcx_doc(points, courses=False):
    """A TCX document: points are (lat, lon, ele or None, watts or None); lat None: no Position."""
    tps = []
    for lat, lon, ele, watts in points:
        pos = "" if lat is None else (f"<Position><LatitudeDegrees>{lat}</LatitudeDegrees>"
                                      f"<LongitudeDegrees>{lon}</LongitudeDegrees></Position>")
        ext = "" if watts is None else (
            '<Extensions><TPX xmlns="http://www.garmin.com/xmlschemas/ActivityExtension/v2">'
            f"<Watts>{watts}</Watts></TPX></Extensions>")
        tps.append(f"<Trackpoint><Time>2020-01-01T00:00:00Z</Time>{pos}{_opt('AltitudeMeters', ele)}{ext}</Trackpoint>")
    track = f"<Track>{''.join(tps)}</Track>"
    if courses:
        inner = f"<Courses><Course><Name>test</Name>{track}</Course></Courses>"
    else:
        inner = f'<Activities><Activity Sport="Biking"><Id>test</Id><Lap>{track}</Lap></Activity></Activities>'
    return ('<?xml version="1.0" encoding="UTF-8"?>'
            '<TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/TrainingCenterDatabase/v2">'
            f"{inner}</TrainingCenterDatabase>")


def line(n, lat0=46.0, lon0=14.0, dlat=2e-4, ele0=500.0, grade_m=0.5):
    """n points going north about 22 m apart, climbing `grade_m` per point."""
    return [(round(lat0 + i * dlat, 7), lon0, round(ele0 + i * grade_m, 2)) for i in range(n)]
