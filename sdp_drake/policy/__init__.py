"""The SDP policy in torch: imports without Drake."""
