"""Independent check of a recording: Python `mcap` + `mcap-protobuf-support` decode every
message using only the schemas embedded in the file. Prints {topic: count} as JSON."""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path: str) -> int:
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "no summary"
        assert summary.statistics is not None, "no statistics"
        assert summary.chunk_indexes, "not chunked"
        for schema, channel, message, proto in reader.iter_decoded_messages():
            assert message.log_time > 0, f"log_time 0 on {channel.topic}"
            assert proto.DESCRIPTOR.full_name == schema.name, (proto.DESCRIPTOR.full_name, schema.name)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert sum(counts.values()) == summary.statistics.message_count
    json.dump(counts, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
