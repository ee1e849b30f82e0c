//! `aeris-topic enclaves`: each node's SROS2 enclave and the DDS topics it may publish, from the topic
//! contract alone (no DDS participant); launch_scripts/security.sh writes the permissions from it.

use aeris_msgs::contract::Publisher;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, default_value_t = 3)]
    uavs: usize,
}

pub fn run(args: Args) {
    for node in Publisher::fleet(args.uavs) {
        out!("{} {}", node.enclave(), node.dds_topics(args.uavs).join(" "));
    }
}
