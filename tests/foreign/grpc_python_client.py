#!/usr/bin/python3
"""A gRPC client fabloc did not write: Debian's python3-grpcio, with stubs generated at run time
from the project's proto/ by protoc. It checks the standard health service, discovers
the Localizer through server reflection, trains a site from a UJIIndoorLoc CSV (a client stream),
lists, gets, localizes and deletes it, and checks the error codes of bad calls.

Usage: grpc_python_client.py --target HOST:PORT --proto-dir DIR --work-dir DIR --csv FILE
                             [--site NAME] [--pzge P --pzgne Q]
Prints one JSON object with what it saw on stdout; exits 0 when every check held, 1 (with the
failed check on stderr) otherwise. tests/server/foreign_client_test.cc runs it.
"""

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys

# The standard health and reflection protos are not shipped by Debian's grpcio; these are the
# parts of them this client uses, with the standard package names and field numbers.
HEALTH_PROTO = """
syntax = "proto3";
package grpc.health.v1;
message HealthCheckRequest { string service = 1; }
message HealthCheckResponse {
  enum ServingStatus { UNKNOWN = 0; SERVING = 1; NOT_SERVING = 2; SERVICE_UNKNOWN = 3; }
  ServingStatus status = 1;
}
service Health { rpc Check(HealthCheckRequest) returns (HealthCheckResponse); }
"""

REFLECTION_PROTO = """
syntax = "proto3";
package grpc.reflection.v1alpha;
message ServerReflectionRequest {
  string host = 1;
  oneof message_request {
    string file_containing_symbol = 4;
    string list_services = 7;
  }
}
message FileDescriptorResponse { repeated bytes file_descriptor_proto = 1; }
message ServiceResponse { string name = 1; }
message ListServiceResponse { repeated ServiceResponse service = 1; }
message ErrorResponse { int32 error_code = 1; string error_message = 2; }
message ServerReflectionResponse {
  string valid_host = 1;
  ServerReflectionRequest original_request = 2;
  oneof message_response {
    FileDescriptorResponse file_descriptor_response = 4;
    ListServiceResponse list_services_response = 6;
    ErrorResponse error_response = 7;
  }
}
service ServerReflection {
  rpc ServerReflectionInfo(stream ServerReflectionRequest) returns (stream ServerReflectionResponse);
}
"""


class CheckFailed(Exception):
    pass


def check(condition, what):
    if not condition:
        raise CheckFailed(what)


def protoc_command():
    """Debian's protoc with its gRPC Python plugin (the compiler the C++ build uses; it knows
    proto3 `optional`), else grpc_tools' bundled protoc."""
    protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
    if protoc and plugin:
        return [protoc, "--plugin=protoc-gen-grpc_python=" + plugin]
    return [sys.executable, "-m", "grpc_tools.protoc"]


def generate_stubs(proto_dir, work_dir):
    """Compiles Python stubs of the project's proto and the two standard ones."""
    std_dir = os.path.join(work_dir, "std_protos")
    os.makedirs(os.path.join(std_dir, "grpc_std"), exist_ok=True)
    with open(os.path.join(std_dir, "grpc_std", "health.proto"), "w") as f:
        f.write(HEALTH_PROTO)
    with open(os.path.join(std_dir, "grpc_std", "reflection.proto"), "w") as f:
        f.write(REFLECTION_PROTO)
    out_dir = os.path.join(work_dir, "stubs")
    os.makedirs(out_dir, exist_ok=True)
    for include, proto in ((proto_dir, "fabloc/v1/localizer.proto"),
                           (std_dir, "grpc_std/health.proto"),
                           (std_dir, "grpc_std/reflection.proto")):
        subprocess.run(protoc_command() + ["-I", include, "--python_out", out_dir,
                                           "--grpc_python_out", out_dir, proto],
                       check=True)
    sys.path.insert(0, out_dir)


def read_uji_csv(path, pb):
    """The CSV's rows as LabelledScan messages (RSSI 100 means not heard)."""
    scans = []
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        waps = [i for i, name in enumerate(header) if name.startswith("WAP")]
        col = {name: i for i, name in enumerate(header)}
        for row in rows:
            scan = pb.LabelledScan(
                location=pb.Location(building=int(row[col["BUILDINGID"]]),
                                     floor=int(row[col["FLOOR"]]),
                                     x=float(row[col["LONGITUDE"]]),
                                     y=float(row[col["LATITUDE"]])),
                user_id=int(row[col["USERID"]]) if "USERID" in col else -1,
                phone_id=int(row[col["PHONEID"]]) if "PHONEID" in col else -1)
            for i in waps:
                rssi = float(row[i])
                if rssi != 100:
                    scan.readings.add(bssid=header[i], rssi_dbm=rssi)
            scans.append(scan)
    return scans


def train_stream(pb, site, options, scans, batch):
    yield pb.TrainRequest(header=pb.TrainRequest.Header(site=site, options=options))
    for start in range(0, len(scans), batch):
        yield pb.TrainRequest(scans=scans[start:start + batch])


def expect_code(grpc, call, code, what):
    try:
        call()
    except grpc.RpcError as error:
        check(error.code() == code, f"{what}: expected {code}, got {error.code()}: {error.details()}")
        return error.details()
    raise CheckFailed(f"{what}: expected {code}, the call succeeded")


def run(args):
    generate_stubs(args.proto_dir, args.work_dir)
    import grpc
    from google.protobuf import descriptor_pb2
    from fabloc.v1 import localizer_pb2 as pb
    from fabloc.v1 import localizer_pb2_grpc as pb_grpc
    from grpc_std import health_pb2, health_pb2_grpc, reflection_pb2, reflection_pb2_grpc

    seen = {}
    channel = grpc.insecure_channel(args.target)
    grpc.channel_ready_future(channel).result(timeout=30)

    health = health_pb2_grpc.HealthStub(channel)
    for service in ("", "fabloc.v1.Localizer"):
        status = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=10).status
        check(status == health_pb2.HealthCheckResponse.SERVING,
              f"health of '{service}' is {status}, not SERVING")
    seen["health"] = "SERVING"

    reflection = reflection_pb2_grpc.ServerReflectionStub(channel)
    answers = list(reflection.ServerReflectionInfo(iter([
        reflection_pb2.ServerReflectionRequest(list_services=""),
        reflection_pb2.ServerReflectionRequest(file_containing_symbol="fabloc.v1.Localizer"),
    ]), timeout=10))
    services = sorted(s.name for s in answers[0].list_services_response.service)
    check("fabloc.v1.Localizer" in services, f"reflection lists {services}, not fabloc.v1.Localizer")
    check("grpc.health.v1.Health" in services, f"reflection lists {services}, not the health service")
    methods = []
    for blob in answers[1].file_descriptor_response.file_descriptor_proto:
        file = descriptor_pb2.FileDescriptorProto.FromString(blob)
        for service in file.service:
            if file.package + "." + service.name == "fabloc.v1.Localizer":
                methods = sorted(m.name for m in service.method)
    check(methods == ["DeleteSite", "GetSite", "ListPlaces", "ListSites", "Localize", "LocalizeBatch", "Train"],
          f"reflected Localizer methods are {methods}")
    seen["reflection"] = {"services": services, "localizer_methods": methods}

    stub = pb_grpc.LocalizerStub(channel)
    scans = read_uji_csv(args.csv, pb)
    options = pb.TrainOptions(pzge=args.pzge, pzgne=args.pzgne)
    trained = stub.Train(train_stream(pb, args.site, options, scans, 100), timeout=300)
    check(trained.site.name == args.site, f"trained site is '{trained.site.name}'")
    check(trained.scans == len(scans), f"server counted {trained.scans} scans, sent {len(scans)}")
    check(trained.site.state == pb.Site.SERVING, f"trained site state {trained.site.state}")
    version = trained.site.model_version
    seen["trained"] = {"model_version": version, "places": trained.site.places,
                       "scans": trained.scans}

    names = [s.name for s in stub.ListSites(pb.ListSitesRequest(), timeout=10).sites]
    check(args.site in names, f"ListSites gave {names}")
    site = stub.GetSite(pb.GetSiteRequest(site=args.site), timeout=10)
    check(site.model_version == version, f"GetSite version {site.model_version} != {version}")
    places = stub.ListPlaces(pb.ListPlacesRequest(site=args.site, page_size=5), timeout=10)
    check(len(places.places) == min(5, site.places) and places.total_size == site.places,
          f"ListPlaces gave {len(places.places)} of {places.total_size} places, the site has {site.places}")

    probe = scans[0]
    answer = stub.Localize(pb.LocalizeRequest(site=args.site, readings=probe.readings, top_k=3),
                           timeout=10)
    check(answer.model_version == version, f"Localize answered with model {answer.model_version}")
    check(len(answer.matches) == 3, f"Localize gave {len(answer.matches)} matches, asked for 3")
    check(answer.known_readings == len(probe.readings),
          f"{answer.known_readings} known readings of {len(probe.readings)}")
    batch = stub.LocalizeBatch(pb.LocalizeBatchRequest(site=args.site, track=True, scans=[
        pb.LocalizeRequest(readings=probe.readings, timestamp_ms=1765000000000),
        pb.LocalizeRequest(readings=probe.readings, timestamp_ms=1765000003000)]), timeout=10)
    check(len(batch.answers) == 2, f"LocalizeBatch gave {len(batch.answers)} answers for 2 scans")
    check(all(a.track_token for a in batch.answers), "a tracked LocalizeBatch answer has no track_token")
    check(not batch.errors, f"LocalizeBatch of two good scans reported errors: {list(batch.errors)}")
    unknown = pb.Reading(bssid="00:00:5e:00:53:ff", rssi_dbm=-60)
    mixed = stub.LocalizeBatch(pb.LocalizeBatchRequest(site=args.site, scans=[
        pb.LocalizeRequest(readings=probe.readings),
        pb.LocalizeRequest(readings=[unknown]),
        pb.LocalizeRequest(readings=probe.readings)]), timeout=10)
    check(len(mixed.answers) == 3, f"LocalizeBatch gave {len(mixed.answers)} answers for 3 scans")
    check([(e.index, e.code, e.reason) for e in mixed.errors] == [(1, "NOT_FOUND", "NO_KNOWN_ACCESS_POINT")],
          f"LocalizeBatch errors for a scan of an unknown access point: {list(mixed.errors)}")
    check(not mixed.answers[1].HasField("location") and mixed.answers[0].HasField("location")
          and mixed.answers[2].HasField("location"), "the failed scan's answer is not the empty one")
    seen["localize"] = {
        "building": answer.location.building, "floor": answer.location.floor,
        "x": answer.location.x, "y": answer.location.y, "confidence": answer.confidence,
        "place_ids": [m.place_id for m in answer.matches],
    }

    seen["errors"] = {
        "unknown_site": expect_code(grpc, lambda: stub.Localize(
            pb.LocalizeRequest(site="no-such-site", readings=probe.readings), timeout=10),
            grpc.StatusCode.NOT_FOUND, "Localize of an unknown site"),
        "no_readings": expect_code(grpc, lambda: stub.Localize(
            pb.LocalizeRequest(site=args.site), timeout=10),
            grpc.StatusCode.INVALID_ARGUMENT, "Localize without readings"),
    }

    stub.DeleteSite(pb.DeleteSiteRequest(site=args.site), timeout=10)
    expect_code(grpc, lambda: stub.GetSite(pb.GetSiteRequest(site=args.site), timeout=10),
                grpc.StatusCode.NOT_FOUND, "GetSite after DeleteSite")
    seen["deleted"] = True
    return seen


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", required=True)
    parser.add_argument("--proto-dir", required=True)
    parser.add_argument("--work-dir", required=True)
    parser.add_argument("--csv", required=True)
    parser.add_argument("--site", default="python-site")
    parser.add_argument("--pzge", type=float, default=0.3)
    parser.add_argument("--pzgne", type=float, default=0.01)
    args = parser.parse_args()
    try:
        seen = run(args)
    except CheckFailed as failure:
        print(f"grpc_python_client: check failed: {failure}", file=sys.stderr)
        return 1
    print(json.dumps(seen, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
