"""``uavsense export``: a run folder's results in the formats GIS and ground stations read.

Any run folder of ``sim``, ``fly`` or ``replay`` (docs/run-folder.md) becomes, in
``RUN/export/`` by default (docs/exports.md):

- GeoTIFFs of the final beliefs and the ground truth, in the UTM zone of the field
  (QGIS, GDAL);
- a GeoJSON of every UAV's flown and planned path and its photos (WGS-84, RFC 7946);
- one QGroundControl ``.plan`` and one Mission Planner ``.waypoints`` per UAV: the photo
  positions as a mission an autopilot flies in AUTO.

Modules, one job each:

==================  =================================================================
``run``             read a run folder: the mission, the photos of ``trajectory.csv``,
                    the final beliefs
``geodesy``         the field frame on the globe: photo positions in degrees, the UTM
                    zone and its EPSG code
``geotiff``         the belief and ground-truth rasters (rasterio, optional: the
                    ``geo`` extra)
``geojson``         the paths and photos as a GeoJSON FeatureCollection
``mission_items``   the mission of one UAV as MAVLink items (take-off, waypoints, RTL)
``qgc_plan``        those items as a QGroundControl ``.plan``, and back
``mp_waypoints``    the same as a ``QGC WPL 110`` ``.waypoints`` file, and back
``writer``          which files an export writes, and where
``command``         the ``export`` subcommand: its arguments and what it prints
==================  =================================================================
"""
