"""Parses a KML file with Python's xml.etree (an XML parser independent of the writer) and prints, as
JSON, its root tag (namespace included), the document's name and description, and each Placemark's
name, description, geometry and number of coordinate tuples. Usage: read_kml.py FILE.kml"""

import json
import sys
import xml.etree.ElementTree as ET

KML = "{http://www.opengis.net/kml/2.2}"


def main(path):
    root = ET.parse(path).getroot()
    document = root.find(f"{KML}Document")
    placemarks = []
    for p in root.iter(f"{KML}Placemark"):
        geometry = next(
            (g for g in p if g.tag in (f"{KML}Point", f"{KML}LineString", f"{KML}Polygon")), None
        )
        coordinates = [c.text.split() for c in p.iter(f"{KML}coordinates")]
        placemarks.append(
            {
                "name": p.findtext(f"{KML}name"),
                "description": p.findtext(f"{KML}description"),
                "geometry": None if geometry is None else geometry.tag.removeprefix(KML),
                "tuples": [[[float(x) for x in t.split(",")] for t in c] for c in coordinates],
            }
        )
    print(json.dumps({
        "root": root.tag,
        "name": None if document is None else document.findtext(f"{KML}name"),
        "description": None if document is None else document.findtext(f"{KML}description"),
        "placemarks": placemarks,
    }))


if __name__ == "__main__":
    main(sys.argv[1])
