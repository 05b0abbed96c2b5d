"""What a plugin author checks a plugin with: the contract checks (contracts) and the fixed MPC
instances they solve (contract_instances). The top room."""
